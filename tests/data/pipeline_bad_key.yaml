sync:
  max_age_s: 0.1
