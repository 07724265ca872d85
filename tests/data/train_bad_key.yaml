train: [{root: source}]
optimiser: adam
