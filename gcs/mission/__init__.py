"""Mission files: the schema blocks (pydantic, one strict base) and the loader with its
one-line errors."""
