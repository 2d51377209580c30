"""The paper's claims in simulation.

Fig. 6 and Experiments I-III (:mod:`.reproduce`), the controller alone (:mod:`.demo`).
"""
