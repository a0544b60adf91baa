"""Device interfaces (:mod:`quadnav.drivers.base`) and hardware drivers behind them."""
