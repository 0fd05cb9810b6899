"""Python environments (gymnasium API) stepped on the host for the jitted loop.
"""
