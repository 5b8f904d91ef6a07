"""The model engine shared by ``identify`` and ``criticize``.

Design
------
One concept per module, data flowing one way::

    damping     the damping models as one registry: blocks (name, count), DSM basis,
                L(ω), the factors φ(ω) = ∂S/∂block, net damping, PSD lines, projection
    layout      the parameter vector: upper triangles of the block matrices, then
                log s; an extension (a criticism effect) appends its own parameters
    forward     H(θ) = S(s)⁻¹ at s = σ + jω (σ = 1/τ: a known exponential window,
                written once here), batched over parameter sets, and the analytic
                Jacobian ∂H = −H ∂S H; ``Misfit`` joins a forward model to data and a
                whitening and offers the fit's protocol residuals(θ) /
                normal_equations(θ)
    noise_model what whitens the residual: a per-line factor W_k over the vectorised
                elements (diagonal today; a correlated H1-type model plugs in as a
                general W_k), the symmetric-pair reduction of the diagonal case, the
                estimated level and its floor R2_FLOOR
    fit         Levenberg–Marquardt with re-whitening, the Laplace covariance, the
                Laplace draws; reports whether it stopped on its tolerance
    datatree    one DataTree builder for emcee and Laplace draws (``method`` and the
                meaning of ``converged`` in the root attributes)

``posterior.identify`` samples ``FRFLikelihood`` (a ``Misfit`` on the symmetric-pair
data plus the priors) with emcee, started and whitened by ``fit``.
``criticism._model.Effect`` is the base M, K, C model on all n² elements; an effect
adds parameters, a change of ``S`` or of the observed ``H``, and optionally analytic
Jacobian columns (finite differences of the forward map in its own columns
otherwise); its fit and draws are this package's. A modal forward model (poles and
residues of measured rows and columns) is a second implementation of the fit's
protocol (``residuals``, ``normal_equations``), with the same whitening.

Convention: ``exp(+jωt)``, receptance ``H = (K − ω²M + jωC + jD)⁻¹``,
``L = Imag H⁻¹`` PSD when passive, ω in rad/s.
"""
