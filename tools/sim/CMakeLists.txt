dvslam_executable(dvslam_sim_tool OUTPUT dvslam-sim
  SOURCES main.cpp sim_app.cpp
  LIBS dvslam::estimation dvslam::offline dvslam::sim_paper dvslam::datasets_mrclam dvslam::eval CLI11::CLI11)
