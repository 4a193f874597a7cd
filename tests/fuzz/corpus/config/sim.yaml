odometry: {}
paper: {}
texture: {}
mrclam: {}
participant: {}
