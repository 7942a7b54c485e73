# Cyclic pursuit over its gain k (configs/custom/pursuit.py): the polygon's radius against the
# theory's rho = v n / (k pi) (docs/laws.md): 1.25, 1.0 and 0.75 m for these gains. The
# criterion takes any common circle; final_radius in each row is the one formed.
name: pursuit-k
base: ../../custom/pursuit.yaml
set:
  criterion.radius: any
  safety.orbit: 1.0
axes:
  law.params.k: [0.2546, 0.3183, 0.4244]
