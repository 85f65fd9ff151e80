"""The paper, regenerated: every study, the figures drawn like the paper's, and a report claim by claim."""
