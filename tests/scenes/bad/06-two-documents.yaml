# expect: :4: the file holds 2 YAML documents
name: a
---
name: b
