"""The paper's audio processing: load and validate recordings, find strikes, cut peak-aligned clips,
compute MCEP and classification features, and compare clips by mel-cepstral distortion.

Modules: ``io`` (load, validate, resample), ``impact`` (strike detection, clipping, the failed-impact
filter), ``features`` (MCEP, MFCC/chroma/mel), ``mcd`` (vectorised distances), ``calibration``
(the detection levels written by ``caver calibrate``). Nothing heavy is imported here.
"""
