<?xml version="1.0"?>
<root>
  <camera>
    <name>camera</name>
    <image_width>640</image_width>
    <image_height>480</image_height>
    <model>
      <type>perspectiveProjWithDistortion</type>
      <px>550.0428347009422</px>
      <py>542.3749930159229</py>
      <u0>308.9704263722822</u0>
      <v0>245.69372629432638</v0>
      <kud>-0.0066268687667561926</kud>
      <kdu>0.006358436046342456</kdu>
    </model>
  </camera>
</root>
