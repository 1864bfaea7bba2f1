//! Evolution strategies with an ask/tell interface (minimising), R1-ES
//! (eqs. 10-15 of the paper) and RPSA population-size control (eqs. 16-20).
