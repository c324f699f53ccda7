<?xml version="1.0"?>
<opencv_storage>
<image_width>640</image_width>
<image_height>480</image_height>
<camera_matrix type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    550.04283470094219 0. 308.97042637228219 0. 542.37499301592288
    245.69372629432638 0. 0. 1.</data></camera_matrix>
<distortion_coefficients type_id="opencv-matrix">
  <rows>5</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    0.052105528369665914 -0.16100313898323027 0. 0. 0.</data></distortion_coefficients>
</opencv_storage>
