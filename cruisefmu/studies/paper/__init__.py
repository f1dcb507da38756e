"""``cruisefmu paper``: the paper's study end to end, and its report.

* ``study``: ``run_study`` calibrates, designs (or reads the designs), flies every
  experiment with every design and engine, and writes metrics.json;
* ``figures``: the report's figures (the engine models, and each experiment's runs);
* ``markdown_report``: report.md from the metrics; ``html_page``: report.html, one
  self-contained page;
* ``report``: ``write_report``, the three above into the study's folder.
"""
