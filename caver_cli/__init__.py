"""CAVER: a toolkit for curious audiovisual exploration by robots that tap objects and listen."""

__version__ = "0.1.0"
