# The deal.II immersed-boundary reference (issue: IB reference). Not built yet.
