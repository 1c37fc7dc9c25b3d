"""HTML and CSV rendering of the tables and series it is given (a pure view)."""
