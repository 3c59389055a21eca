"""Model core of Lei, Li & Pang (2021): the AUV plant, path guidance and the controllers.

Plain Python and the standard library only (it runs inside FMUs); no FMI here. One function
per equation of the paper, each docstring giving the paper's equation number and the units;
docs/model.md states the model and the laws and links each equation to its function.
"""
