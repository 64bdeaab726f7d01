"""`python -m simscenes.io.sparsity`: the modes as the Markdown table docs/FORMAT.md holds."""

from . import table

print(table())
