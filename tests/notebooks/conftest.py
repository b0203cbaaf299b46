# Reference solutions are imported by the notebooks under test, not collected here.
collect_ignore = ["solutions"]
