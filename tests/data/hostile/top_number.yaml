# expect: expected a mapping at the top level
1e999
