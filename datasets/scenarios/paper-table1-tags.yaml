extends: paper-table1
name: paper-table1-tags
description: "paper-table1 with the tag cylinder (an AprilTag on each of eight faces) for the dots: rendered, found by the tag detector"
suite: [tags]
target: tag-cylinder
