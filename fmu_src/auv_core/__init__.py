"""Model core of Lei, Li & Pang (2021): the AUV plant, path guidance and the controllers.

Plain Python and the standard library only (it runs inside FMUs); no FMI here. One function
per equation of the spec (``../shared/spec/auv-model-and-control.md``), each docstring
giving the equation number and units.
"""
