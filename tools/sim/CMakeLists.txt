dvslam_executable(dvslam_sim_tool OUTPUT dvslam-sim
  SOURCES main.cpp sim_app.cpp relocalize_trials.cpp
  LIBS dvslam::estimation dvslam::offline dvslam::localization dvslam::checkpoint dvslam::sim_paper dvslam::datasets_mrclam dvslam::eval CLI11::CLI11)
