# (filled as the library lands)
