"""Decision quality: the advisory policy against the 40 gal threshold, line speed and the
best action in hindsight, over a matrix of earthquakes, speeds and warning times."""
