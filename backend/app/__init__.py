"""Building blocks of the web application (``backend.main`` assembles them).

==============  ===========================================================================
module          concern
==============  ===========================================================================
bootstrap       database engine, migrations, seeding and upgrading calibrations at start-up
middleware      request body limit
errors          the one table mapping domain errors to HTTP statuses, and the error handlers
static          the dashboard, plotly.js and the offline API docs
==============  ===========================================================================
"""
