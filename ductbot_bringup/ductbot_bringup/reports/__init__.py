"""Analysis reports (Markdown / HTML with figures) from recorded or offline runs."""
