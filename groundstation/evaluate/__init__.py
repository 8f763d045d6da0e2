"""Monte Carlo evaluation of the controllers.

N randomised lockstep flights per controller through the real flight session and cflib, over
the same sampled scenarios for every controller (``scenarios``); each flight is one
independent task (``runner``: a local process pool, or a Dask distributed scheduler); the
summaries are reduced to success rates with Wilson intervals, RMSE and hold distributions and
classified failure modes (``results``), and written as Markdown, JSON and a figure
(``report``). ``groundstation evaluate`` is the command line.
"""

from groundstation.evaluate.scenarios import Scenario, sample

__all__ = ["Scenario", "sample"]
