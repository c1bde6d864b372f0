"""Stage: scene graphs, the class/predicate vocabulary, and English <-> graph (imports nothing else)."""
