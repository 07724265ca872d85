preset: campus
seed: 3
trees: 12
