# expect: expected a mapping at the top level
- model   # <-- here
- horizon
