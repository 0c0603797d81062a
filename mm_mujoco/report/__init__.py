"""What a person reads: figures, markdown and HTML pages."""
