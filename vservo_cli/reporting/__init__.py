"""The report: the paper's suite laid out as its tables and figures, with the findings in words."""
