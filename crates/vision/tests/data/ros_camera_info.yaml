image_width: 640
image_height: 480
camera_name: deck_camera
camera_matrix:
  rows: 3
  cols: 3
  data: [520.5, 0, 321.7, 0, 518.25, 238.9, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.28, 0.093, 0.0012, -0.0007, -0.014]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [430.2, 0, 318.4, 0, 0, 455.9, 236.1, 0, 0, 0, 1, 0]
