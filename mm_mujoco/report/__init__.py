"""What a person reads: figures (matplotlib), markdown and HTML pages."""
