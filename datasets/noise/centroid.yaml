# What the dot tracker makes of a rendered dot: the model of vservo_cli/sim/centroid_noise.py,
# which ProjectedDots draws from at feature level (feature_noise: model). Data, written by
# `python benchmarks/fit_centroid_noise.py`: run it again rather than edit by hand.
# σ = s·(r/5 px)^q·cos^(−p) px along each ellipse's minor and major axis (r its semi-major axis
# in px, cos its obliquity's), over the ranges of `sample` (beyond them, their ends); the noise
# part at level_px (the pixel_noise of 2 grey levels of image noise) and in proportion to it,
# the rendering part whatever the noise; length_px the rendering part's correlation length
# along the dot's path, offset_px its mean (u, v). `measured` is what the fit printed.
fitted:
- key: model
  fitted_on: ['paper-table1, every calibration perfect, seeds 1-4', 'paper-table2-trans, every calibration perfect,
      seeds 1-4']
  why: 'the feature-level observer''s noise, to agree with what the image pipeline''s tracker makes: the poses of
    closed-loop runs through the images, rendered and tracked again as TrackedImages does, each tracked dot against
    its projected centre'
  command: python benchmarks/fit_centroid_noise.py
  date: '2026-12-21'
model:
  level_px: 0.3
  minor_noise: {s: 0.003759, q: -0.254242, p: -0.320474}
  major_noise: {s: 0.003532, q: -0.384192, p: 0.607515}
  minor_render: {s: 0.011589, q: 0.259714, p: -0.095761}
  major_render: {s: 0.010344, q: 0.404365, p: 0.781412}
  length_px: 0.05136
  offset_px: [0.00555, 0.00801]
sample:
  runs: 8
  frames: 1240
  dots: 11838
  consecutive_pairs: 11758
  radius_px: [3.887, 7.284]
  cos: [0.25, 0.999]
  render: {noise_grey_levels: 2.0, texture: 20.0}
measured:
  total_std_px: [0.01517, 0.01501]
  render_std_px: [0.01277, 0.01355]
  noise_std_px: [0.00402, 0.00442]
  bias_rms_px: [0.00722, 0.00511]
  bias_max_px: 0.01748
  bias_closed_form_within_px: 1.2e-05
  twice_noise_ratio: 1.975
  noise_lag1_correlation: [0.015, 0.025]
  render_lag1_correlation_by_move:
  - moved_px: [0, 0.01]
    pairs: 239
    minor: 0.912
    major: 0.927
  - moved_px: [0.01, 0.03]
    pairs: 1130
    minor: 0.738
    major: 0.659
  - moved_px: [0.03, 0.06]
    pairs: 1631
    minor: 0.414
    major: 0.437
  - moved_px: [0.06, 0.12]
    pairs: 2524
    minor: 0.122
    major: 0.054
  - moved_px: [0.12, 0.3]
    pairs: 4023
    minor: -0.002
    major: 0.016
  - moved_px: [0.3, 100]
    pairs: 2211
    minor: 0.063
    major: -0.035
  axes_correlation: {noise: -0.003, render: 0.026}
  uv_correlation: {noise: 0.258, render: 0.281}
