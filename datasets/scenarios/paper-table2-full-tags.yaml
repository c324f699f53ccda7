extends: paper-table2-full
name: paper-table2-full-tags
description: "paper-table2-full with the tag cylinder (an AprilTag on each of eight faces) for the dots: rendered, found by the tag detector"
suite: [tags]
target: tag-cylinder
