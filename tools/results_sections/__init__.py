"""The sections of docs/results.md, one module per bench (tools/results_page.py puts them
together): each section is a function of its bench's JSON that returns markdown."""
