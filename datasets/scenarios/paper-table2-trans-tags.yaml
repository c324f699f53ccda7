extends: paper-table2-trans
name: paper-table2-trans-tags
description: "paper-table2-trans with the tag cylinder (an AprilTag on each of eight faces) for the dots: rendered, found by the tag detector"
suite: [tags]
target: tag-cylinder
