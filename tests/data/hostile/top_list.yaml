# expect: expected a mapping at the top level (model:, objective:, horizon:, parameters:), got a list
- model
- horizon
