"""Result schema, run folders, scoring and the generated tables."""
