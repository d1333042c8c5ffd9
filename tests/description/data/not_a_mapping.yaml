# a robot file must be a mapping, not a list
- name: waist
- name: shoulder
