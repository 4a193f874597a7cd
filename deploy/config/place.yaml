# place_recognition: keyframe database over the front-end's SURF descriptors; verified loops are
# published on rt/dvslam/place/match for every estimator. The vocabulary is trained at build time
# (tools/place/CMakeLists.txt: build/share/vocabulary.pb, on the twin_loops world).
service: {name: place}
place_recognition:
  vocabulary: ../../build/share/vocabulary.pb
  keyframe_every: 5
