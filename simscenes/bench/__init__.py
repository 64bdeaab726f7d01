"""The bench: what judges any relocalizer, whoever made it (the poses file every method writes
and the judge reads, and the pictures of its results)."""
