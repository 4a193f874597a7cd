# camera_capture on the embedded synthetic world (rendered stereo 640x480 at the world's 10 Hz).
service: {name: camera}
camera_capture:
  source: synthetic
  world: office_loop
  rate: 1.0            # real time
  pace: realtime
