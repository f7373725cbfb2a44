"""bactosim: the command line over :mod:`flowfem`, :mod:`tracker` and :mod:`cases`."""
