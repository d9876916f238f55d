"""The plumbing every experiment shares, written once: the command line and the trials through the
sweep runner (``runner``), the results files and where the committed ones live (``results``), the
figures (``figures``) and the helpers of the findings modules (``findings``)."""
