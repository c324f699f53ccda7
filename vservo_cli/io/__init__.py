"""Files in and out: camera files, image sources, result tables. Nothing here knows the maths."""
