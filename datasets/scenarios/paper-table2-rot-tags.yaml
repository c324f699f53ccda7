extends: paper-table2-rot
name: paper-table2-rot-tags
description: "paper-table2-rot with the tag cylinder (an AprilTag on each of eight faces) for the dots: rendered, found by the tag detector"
suite: [tags]
target: tag-cylinder
