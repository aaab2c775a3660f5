"""The control panel (``rx200-gui``): the Armlab paper's GUI as a web page for the sim and the real arm.

``server`` (HTTP server and ``Panel``; the command line is ``rx200_learn.scripts.rx200_gui``), ``controller`` (arm
loop and perception threads), ``backend`` (sim env or real arm), ``motion`` (click to grab / drop, teach and
repeat), ``overlays`` (what the views draw, as JSON), ``plots`` (the paper's Figs. 8-9), ``recording`` (rx200-record
from the page), ``static/`` (the page: HTML, JS, CSS; no external scripts).
"""
