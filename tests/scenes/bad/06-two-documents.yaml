# expect: :3: the file holds more than one YAML document
name: a
---
name: b
