"""The paper's studies (``pinclear paper 3r|5r|cpm``): figures, CSVs, summaries."""
