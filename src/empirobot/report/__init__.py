"""Reports: tables, figures and the HTML report."""
