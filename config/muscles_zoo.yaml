# A muscle zoo, mouse to human, merged into the default config:
#   snakemake -j2 --configfile config/config.yaml config/muscles_zoo.yaml
# docs/muscle_zoo.md tables what each gives (rendered from the artefacts by
# workflow/scripts/zoo_table.py).  Loads, the rig and the studies scale with each muscle.
#
# Rules used where a paper gives no Hill constants in newtons and metres per second:
#   A = (a/F0) F_max_N;  B = (a/F0) v_max with v_max = (v_max in L_opt/s) x L_opt
#   (Hill's b = a v_max / F0);  k_SE_N_m = F_max_N / (eps0 L_slack): the series elastic
#   element (tendon plus aponeurosis) linearised to reach F_max at eps0 = 4 % strain of its
#   slack length (Geyer & Herr 2010's reference strain; Zajac 1989: 3.3 % tendon strain at F0).
#   kappa_v = 0 throughout (the paper's assumption when deriving R_PDE, D_PDE,max).
# Values marked "approx." are rounded literature magnitudes, not one specimen's data.
muscles:
  mouse_edl:
    # mouse extensor digitorum longus: F0 ~ 0.4 N, L_opt ~ 5.5 mm, v_max ~ 10 L_opt/s
    # (approx., Brooks & Faulkner 1988, J Physiol 404:71; Askew & Marsh 1997, J Exp Biol
    # 200:3119); a/F0 = 0.25 (Hill 1938); L_slack ~ 8 mm (approx.) -> k = 0.4/(0.04*0.008)
    F_max_N: 0.4
    hill_A_N: 0.1
    hill_B_m_s: 0.01375
    kappa_v: 0.0
    k_SE_N_m: 1250.0
  frog_sartorius:
    # frog sartorius at 0 C: a/P0 = 0.25, b = 0.33 L0/s (Hill 1938, Proc R Soc B 126:136),
    # P0 ~ 0.6 N, L0 ~ 30 mm (approx.); series elastic extension ~ 3 % of L0 at P0 (Jewell &
    # Wilkie 1958, J Physiol 143:515) -> k = 0.6/(0.03*0.03)
    F_max_N: 0.6
    hill_A_N: 0.15
    hill_B_m_s: 0.0099
    kappa_v: 0.0
    k_SE_N_m: 667.0
  cat_soleus:
    # cat soleus: F0 ~ 21.5 N (Spector et al. 1980, J Neurophysiol 44:951), L_opt ~ 38 mm
    # (Sacks & Roy 1982, J Morphol 173:185), v_max ~ 4.5 L_opt/s, a/F0 = 0.2 (slow muscle,
    # approx.); L_slack ~ 70 mm (approx.) -> k = 21.5/(0.04*0.07)
    F_max_N: 21.5
    hill_A_N: 4.3
    hill_B_m_s: 0.0342
    kappa_v: 0.0
    k_SE_N_m: 7680.0
  human_tibialis_anterior:
    # Geyer & Herr 2010 (IEEE Trans Neural Syst Rehabil Eng 18:263), TA: F_max 800 N,
    # l_opt 0.06 m, v_max 12 l_opt/s, l_slack 0.24 m; a/F0 = 0.25 (Hill 1938)
    F_max_N: 800.0
    hill_A_N: 200.0
    hill_B_m_s: 0.18
    kappa_v: 0.0
    k_SE_N_m: 83333.0
  human_soleus:
    # Geyer & Herr 2010, SOL: F_max 4000 N, l_opt 0.04 m, v_max 6 l_opt/s, l_slack 0.26 m
    F_max_N: 4000.0
    hill_A_N: 1000.0
    hill_B_m_s: 0.06
    kappa_v: 0.0
    k_SE_N_m: 384615.0
  human_vasti:
    # Geyer & Herr 2010, VAS: F_max 6000 N, l_opt 0.08 m, v_max 12 l_opt/s, l_slack 0.23 m
    F_max_N: 6000.0
    hill_A_N: 1500.0
    hill_B_m_s: 0.24
    kappa_v: 0.0
    k_SE_N_m: 652174.0
