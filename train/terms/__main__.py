"""`python -m simscenes_train.terms`: the loss terms as the Markdown table docs/ARCHITECTURE.md holds."""

from . import table

print(table())
