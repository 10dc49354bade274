"""The tactile sensors' calibration: the files it makes and how they are found and read,
the camera's own calibration, the procedures run on calibration scenes or with a person at
the real hand, and the stage runner.

- `store.py`: how every calibration file is written and read (format versions, one error);
- `directory.py`: a sensor's calibration directory and the whole set loaded from it;
- `camera.py`: the tactile camera calibrated from checkerboard images;
- `procedures.py`: the calibration procedures, driving a backend through the HAL, and
  their fits;
- `guided.py`: the same stages on the real hand, a person doing what the scenes do;
- `board_views.py`: which checkerboard views a person's presentation gives, and coverage;
- `stages.py`: the stages run in order and their files written (`trrg-calibrate`).
"""
