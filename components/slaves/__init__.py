"""pythonfmu slaves: one thin class per FMU mapping ports to the model functions."""
