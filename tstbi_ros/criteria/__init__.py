"""Running-safety and ride-comfort criteria that the model, the random-vibration study and the
safety core all apply: the limit sets, their errors, and the crossing-rate formula of the
first-passage estimates."""
