"""The plant stages: model, equilibrium, linearisation, discretisation, prediction."""
